"""analyses/worstcase."""
