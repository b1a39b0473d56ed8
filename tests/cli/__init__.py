"""Tests of robosched.cli."""
