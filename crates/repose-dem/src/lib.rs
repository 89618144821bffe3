//! repose-dem: discrete element simulation of the cylinder-lift heap test (SPEC.md §1–4).
