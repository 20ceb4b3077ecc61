"""LAMMPS-style input and output shared by the LIGGGHTS and LAMMPS adapters.

LIGGGHTS is a fork of LAMMPS: both read the same ``read_data`` file, hold particles with the same fixes
(``fix freeze``, ``fix move linear``, ``fix nve/sphere``, ``fix gravity``), write the same ``fix print``
tables and ``dump custom`` files and print the same log lines.  That common recipe lives here, once:

- :mod:`.inputs`: the data file, the atom-type layout and the shared parts of the input script;
- :mod:`.mapping`: holding modes, MPI grid, the plane and domain checks;
- :mod:`.parse`: the log, table and dump parsers;
- :mod:`.outputs`: reading a finished run into the Result arrays;
- :mod:`.engine`: :class:`FamilyEngine`, the Engine behaviour both adapters share.

What differs — the contact law (LIGGGHTS' ``pair_style gran`` with per-type tables, LAMMPS' ``pair_style
granular`` with one ``pair_coeff`` per type pair), a few syntax details and how a failed run is reported —
stays in :mod:`adapters.liggghts` and :mod:`adapters.lammps`.  Nothing here imports either adapter.
"""
