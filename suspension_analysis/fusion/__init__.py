"""fusion subpackage."""
