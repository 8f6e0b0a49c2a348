"""Runnable examples 2.1–2.3 of thesis §2.5, installed as console scripts; each saves figures."""
