"""Version of the operator-interface schema.

Bump :data:`SCHEMA_VERSION` whenever channels, modes, moods or behaviors change in a way that makes an
existing dataset or checkpoint mean something else; write the reason in ``docs/interface.md``.
"""

SCHEMA_VERSION: int = 1
