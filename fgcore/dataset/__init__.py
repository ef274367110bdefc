"""The object dataset (stage ``augment``).

Modules: ``procedural`` (mug/bowl/bottle generators), ``shapes`` (profiles, revolve, tubes,
booleans), ``canonical`` (canonical frame), ``repair`` (repair or reject), ``loaders``
(ShapeNetCore v2 and ACRONYM), ``augment`` (taper/stretch, split), ``objects`` (``objects/v1``
table, ``load_mesh``), ``config`` (``AugmentConfig``), ``pipeline`` (``run_augment``), ``sheet``
(contact sheet).
"""
