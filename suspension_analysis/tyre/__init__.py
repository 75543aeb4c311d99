"""tyre subpackage."""
