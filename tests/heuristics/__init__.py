"""Tests of robosched.heuristics."""
