"""Asynchronous policy serving (a later issue)."""
