"""Attune: socially assistive robot therapy that adapts to each patient."""
