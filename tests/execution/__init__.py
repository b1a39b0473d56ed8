"""Tests of robosched.execution."""
