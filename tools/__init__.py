"""Development tools (not installed): import-linter contract types."""
