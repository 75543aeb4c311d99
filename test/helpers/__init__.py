"""Plain helper functions shared by the test modules (fixtures live in ``test/conftest.py``).

Test modules import helpers from here, never from one another, so that each test module stands alone.
"""
