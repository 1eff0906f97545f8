"""Declarative YAML studies: design space -> cached jobs -> CSV table and plots."""
