"""The accounts' roles, in a module of their own: the command line reads them without a database."""

# What each may do is in docs/security.md ("who may do what"); the rules are the domains' auth.py.
ROLES = ("admin", "clinician", "researcher")
