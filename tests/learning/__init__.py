"""Tests of robosched.learning."""
