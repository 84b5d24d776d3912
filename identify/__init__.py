"""Identification: from a rig's logs to a config (issue 13, docs/identification.md)."""
