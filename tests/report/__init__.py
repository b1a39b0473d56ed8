"""Tests of robosched.report."""
