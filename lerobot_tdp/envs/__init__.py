"""Environments and the demonstration tasks built on them (simulator + privileged expert + dataset schema)."""
