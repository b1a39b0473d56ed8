"""Tests of robosched.importers."""
