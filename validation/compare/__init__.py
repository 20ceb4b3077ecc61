"""Cross-engine validation: contact-law curves, the two-particle collision suite, Chung & Ooi (2011), reports.

Every check produces rows of one tidy table (engine, case, quantity, value, reference, rel_error, tolerance,
passed, model, note); ``passed`` is None for rows that are informative only or not realizable.
"""
