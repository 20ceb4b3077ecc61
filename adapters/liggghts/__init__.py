"""The LIGGGHTS 3.8.0 engine: Scene → ``in.dragbench`` + ``particles.data`` → ``liggghts`` → Result.

``LiggghtsEngine(mpi_ranks=1, processors=None, closest=False, timeout=None, binary=None)`` (options, MPI launch,
version probe and result reading are the LAMMPS family's, :class:`adapters.lammps_family.engine.FamilyEngine`):
- binary: the LIGGGHTS executable; default ``$DRAGBENCH_LIGGGHTS`` when set (a source build, say), else
  Debian's ``liggghts``; the version recorded in results is read from this binary's log header;
- profile: binary ``liggghts``; with ``mpi_ranks > 1`` the launcher ``mpirun --allow-run-as-root -np N`` and a
  ``processors`` grid that splits the longest periodic axis (:func:`mapping.processor_grid`), or the given one;
- template: :func:`inputs.input_script` / :func:`inputs.data_file_text` (what the run looks like is in the
  docstring of :mod:`adapters.liggghts.inputs`; the parameter mapping in :mod:`adapters.liggghts.mapping`);
- ``check`` raises UnrealizableOption for contact-model options LIGGGHTS cannot realize (unless
  ``closest``, which runs the closest and lists the differences in ``metadata['deviations']``) and
  SceneNotSupported for scenes it cannot hold (oblique planes, negative ν, e_L outside (0.05, 1]).

Time convention: LIGGGHTS integrates with velocity Verlet; a sample after step s holds positions, velocities
and the contact forces evaluated at t = s·dt.
"""
from __future__ import annotations

from pathlib import Path

from adapters.base import EngineConventions, run_logged, tail
from adapters.errors import EngineDiverged, EngineError
from adapters.lammps_family.engine import FamilyEngine
from adapters.lammps_family.parse import log_errors
from adapters.progress import line_buffered_env
from adapters.scene import Scene

from . import inputs, mapping, parse


__all__ = ["LiggghtsEngine", "LOG_NAME", "INSTALL_HINT", "BINARY_ENV"]

LOG_NAME = "liggghts.log"
BINARY_ENV = "DRAGBENCH_LIGGGHTS"     #: environment variable naming the liggghts executable
INSTALL_HINT = "install with apt-get install -y liggghts"


class LiggghtsEngine(FamilyEngine):
    """LIGGGHTS-PUBLIC 3.8.0 (Debian) behind the dragbench Engine interface.  Immutable configuration.

    Default timeout: 60 s (start-up, MPI launch) plus the scene's particle-steps at 3e5 particle-steps/s,
    about 20× below the 5.7e6 per CPU second measured on the 5 000-grain benchmark bed
    (benchmarks/README.md); on timeout the whole process group (mpirun and its ranks) is stopped.
    """

    name = "liggghts"
    #: spring, cap, twist and arm as its CAPABILITIES table states them (adapters/liggghts/mapping.py)
    conventions = EngineConventions.from_capabilities(mapping.CAPABILITIES, precisions=("double",))
    LABEL = "LIGGGHTS"
    DEFAULT_BINARY = "liggghts"
    BINARY_ENV = BINARY_ENV
    INSTALL_HINT = INSTALL_HINT
    LOG_NAME = LOG_NAME
    inputs, mapping, parse = inputs, mapping, parse
    _VERSION_CACHE = {}
    TIMEOUT_FLOOR = 60.0
    MIN_SPEED = 3e5
    BYTES_PER_PARTICLE = 1e4       #: per-atom arrays, neighbour lists and contact histories

    def output_names(self, scene: Scene) -> list[str]:
        return super().output_names(scene) + [inputs.GUARD_OUTPUT]

    def execute(self, scene: Scene, workdir: Path) -> float:
        """Run LIGGGHTS; EngineDiverged when its divergence check or a lost-atoms error stopped the run."""
        try:
            # line-buffered: LIGGGHTS' screen output to a file comes in 4 kB blocks otherwise (adapters/progress.py)
            return run_logged(self.command(), Path(workdir), LOG_NAME, timeout=self.run_timeout(scene),
                              env={**line_buffered_env(), **self.profile.env}, progress=self.run_progress(scene))
        except EngineDiverged:
            raise
        except EngineError as exc:
            if type(exc) is EngineError:
                _raise_if_diverged(scene, Path(workdir), exc)
            raise

    def engine_metadata(self, scene: Scene, plan: inputs.Plan) -> dict:
        return {"liggghts_settings": mapping.model_settings(scene), "restitution_input": plan.restitution.tolist()}


# ----------------------------------------------------------------------------------------- helpers
def _raise_if_diverged(scene: Scene, workdir: Path, exc: EngineError) -> None:
    log_path = workdir / LOG_NAME
    text = log_path.read_text(errors="replace") if log_path.exists() else ""
    if any(inputs.GUARD_ERROR in e for e in log_errors(text)):
        from adapters.policy import divergence_limits

        limit = divergence_limits(scene).kinetic_energy
        raise EngineDiverged(f"liggghts run diverged: kinetic energy above {limit:.4g} J (the divergence limit)",
                             workdir, tail(text)) from None
    lost = [e for e in log_errors(text) if "lost atoms" in e.lower()]
    if lost:
        raise EngineDiverged(f"liggghts run diverged: {lost[0]}", workdir, tail(text)) from None
