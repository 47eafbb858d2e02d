"""Exact finite-CMDP analysis of LGAIL: Algorithm 1 with exact policy evaluation, the ground truth
g(theta*) by a convex program, and the numerical check of Theorem 1 and Remark 1 (docs/theory.md)."""
