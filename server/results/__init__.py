"""`hexroad bench all`: the recipes behind the README's measured figures, their stored runs, the table."""
