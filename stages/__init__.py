"""Thin DVC stage entry points: parse options, load the typed config, call one fgcore function.

Each module ``<name>.py`` defines ``main(...)``, registered as ``funcgrasp <name>``.
"""
