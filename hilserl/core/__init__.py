"""Plumbing every part shares: files, checks, seeding, the machine, evaluation, policies."""
