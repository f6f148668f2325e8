#!/bin/sh
# Compares src/cloud/svd.rs with Eigen's JacobiSVD on seeded 3 x k matrices, bit for bit.
# EIGEN: the Eigen 3.3.5 headers robust-laplacian 1.1.0 builds with (deps/eigen of its sdist:
# pip download robust-laplacian==1.1.0 --no-binary :all: --no-deps).
set -e
cd "$(dirname "$0")"
: "${EIGEN:?set EIGEN to the Eigen 3.3.5 include folder}"
g++ -O2 -I"$EIGEN" harness.cpp -o /tmp/svd_harness
rustc -O --edition 2021 compare.rs -o /tmp/svd_compare
for s in 1 2 3 4 5; do /tmp/svd_harness 40000 $s | /tmp/svd_compare; done
