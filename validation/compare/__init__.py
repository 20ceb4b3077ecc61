"""Cross-engine validation: contact-law curves, the two-particle collision suite, Chung & Ooi (2011), reports,
and engines' Results of one scene paired sample by sample (:mod:`validation.compare.results`).

Every check is a :class:`validation.checks.Check` record (engine, case, quantity, value, reference, rel_error,
tolerance, passed, model, note); ``passed`` is None for records that are informative only or not realizable.
"""
