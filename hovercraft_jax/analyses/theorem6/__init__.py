"""analyses/theorem6."""
