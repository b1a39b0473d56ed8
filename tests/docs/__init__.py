"""Tests of the documentation (guide snippets, tour, site build)."""
