"""Tests of the fiber sensor package."""
