"""Tests of robosched.problems."""
