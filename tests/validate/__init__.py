"""Tests of robosched.validate."""
