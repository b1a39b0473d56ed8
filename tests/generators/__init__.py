"""Tests of robosched.generators."""
