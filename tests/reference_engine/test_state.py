"""The named kernel structures: Law's switches are part of its type (the compiled kernel reads them there)."""
from __future__ import annotations

import itertools
import pickle

from reference_engine.forces import switches
from reference_engine.state import Law


def test_every_law_carries_its_switches_in_its_class():
    for key in itertools.product((False, True), repeat=len(Law.SWITCHES)):
        law = Law(None, *key, 1e-5)
        assert isinstance(law, Law)
        assert type(law).switches == key == tuple(getattr(law, name) for name in Law.SWITCHES)
        assert switches(law) == key


def test_replace_and_pickle_keep_class_and_fields_in_step():
    """namedtuple's _replace and _make bypass __new__; a changed switch must still change the class, or the
    kernel would run the old law."""
    law = Law(0.5, True, False, False, False, False, 1e-5)
    capped = law._replace(cap_total=True)
    assert capped.cap_total and type(capped).switches == (True, False, True, False, False)
    assert type(law._replace(dt=2e-5)) is type(law)
    back = pickle.loads(pickle.dumps(capped))
    assert back == capped and type(back) is type(capped)
    assert type(Law._make(tuple(capped))) is type(capped)
