"""Generated code (numpy, C99), schema and EQUATIONS.md; see derivation/. Do not edit."""
