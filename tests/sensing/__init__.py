"""Tests of aerial_vantage.sensing, one file per module."""
