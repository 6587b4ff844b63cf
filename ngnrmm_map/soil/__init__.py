"""Soil state and the Simple Terramechanics soil database."""
