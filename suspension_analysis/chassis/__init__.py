"""chassis subpackage."""
