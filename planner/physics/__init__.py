"""Physics verification of grasps in MuJoCo (DESIGN.md section 8a): generated hand models,
convex decomposition of objects, named protocols and the verification itself."""
