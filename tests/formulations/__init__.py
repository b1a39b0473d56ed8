"""Tests of robosched.formulations."""
