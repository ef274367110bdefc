"""Tests of fgcore.dataset (a package so module names cannot clash with other test folders)."""
