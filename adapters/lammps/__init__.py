"""The LAMMPS engine (GRANULAR ``pair_style granular``): Scene → ``in.dragbench`` + ``particles.data`` → ``lmp``.

``LammpsEngine(mpi_ranks=1, processors=None, closest=False, timeout=None, binary=None, precision="double")``
(options, MPI launch, version probe and result reading are the LAMMPS family's,
:class:`adapters.lammps_family.engine.FamilyEngine`):
- profile: binary ``lmp`` (Debian package ``lammps``; ``binary``, else ``$DRAGBENCH_LAMMPS``, overrides it); with
  ``mpi_ranks > 1`` the launcher ``mpirun --allow-run-as-root -np N`` and a ``processors`` grid along the
  longest periodic axis, or the given one;
- template: :func:`inputs.input_script` / :func:`inputs.data_file_text` (the run's layout is in the docstring of
  :mod:`adapters.lammps.inputs`, the parameter mapping in :mod:`adapters.lammps.mapping`);
- ``check`` raises UnrealizableOption for contact-model options LAMMPS cannot realize (the elastic-only
  Coulomb cap) unless ``closest``, which runs the closest and lists the differences in
  ``metadata['deviations']``, and SceneNotSupported for scenes it cannot hold.

Time convention: velocity Verlet; a sample after step s holds positions, velocities and the contact forces
evaluated at t = s·dt (as LIGGGHTS and the reference engine).
"""
from __future__ import annotations

from pathlib import Path

from adapters.base import EngineConventions, run_logged, tail
from adapters.errors import EngineError, EngineTimeout
from adapters.lammps_family.engine import FamilyEngine
from adapters.lammps_family.parse import log_errors
from adapters.scene import Scene

from . import inputs, mapping, parse

__all__ = ["LammpsEngine", "LOG_NAME", "INSTALL_HINT", "BINARY_ENV"]

LOG_NAME = "lammps.log"
INSTALL_HINT = "install with apt-get install -y lammps (Debian's build includes the GRANULAR package)"
BINARY_ENV = "DRAGBENCH_LAMMPS"
DEFAULT_BINARY = "lmp"


class LammpsEngine(FamilyEngine):
    """LAMMPS ``pair_style granular`` behind the dragbench Engine interface.  Immutable configuration."""

    name = "lammps"
    #: spring, cap, twist and arm as its CAPABILITIES table states them (adapters/lammps/mapping.py)
    conventions = EngineConventions.from_capabilities(mapping.CAPABILITIES, precisions=("double",))
    LABEL = "LAMMPS"
    DEFAULT_BINARY = DEFAULT_BINARY
    BINARY_ENV = BINARY_ENV
    INSTALL_HINT = INSTALL_HINT
    LOG_NAME = LOG_NAME
    EXTRA_ARGS = ("-nocite",)
    inputs, mapping, parse = inputs, mapping, parse
    _VERSION_CACHE = {}

    def execute(self, scene: Scene, workdir: Path) -> float:
        workdir = Path(workdir)
        try:
            return run_logged(self.command(), workdir, LOG_NAME, timeout=self.timeout, env=self.profile.env,
                              progress=self.run_progress(scene))
        except EngineTimeout:
            raise
        except EngineError:
            # LAMMPS exits non-zero on ERROR; name the ERROR line rather than only the status
            text = (workdir / LOG_NAME).read_text(errors="replace") if (workdir / LOG_NAME).exists() else ""
            errors = log_errors(text)
            if errors:
                raise EngineError(f"lammps reported: {errors[0]}", workdir, tail(text)) from None
            raise

    def engine_metadata(self, scene: Scene, plan: inputs.Plan) -> dict:
        return {"lammps_pair_coeff": {f"{a} {b}": c.as_dict() for (a, b), c in sorted(plan.coeffs.items())},
                "known_differences": mapping.known_differences(scene),
                "plane_torque_arm": mapping.PLANE_TORQUE_ARM}
