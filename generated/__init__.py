"""Generated code (numpy, C99) and EQUATIONS.md; see derivation/. Do not edit."""
