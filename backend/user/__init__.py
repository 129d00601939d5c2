"""Accounts: users and their roles."""
