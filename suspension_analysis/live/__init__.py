"""live subpackage."""
