"""Tests of aerial_vantage.perception, one file per module."""
