"""bilevel: bilevel optimisation with convex lower levels, on CasADi."""
