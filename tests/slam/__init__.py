"""Tests of activeslam.slam."""
