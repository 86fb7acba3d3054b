"""Configuration: the parameter schema, YAML reading, size distributions and run limits."""
