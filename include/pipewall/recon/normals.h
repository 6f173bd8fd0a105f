#pragma once

#include <cstddef>

#include "pipewall/recon/wall_points.h"
#include "pipewall/types.h"

namespace pipewall {

/// Parameters of the normal estimation and orientation of one wall's points.
struct NormalParams {
    /// Neighbours (the point itself included) of the PCA plane fit and of the orientation graph,
    /// >= 3.
    int k = 16;
    /// A normal whose |n · e_r| is below this (e_r = radial unit vector) is "unsure" (pit flanks,
    /// pipe ends) and takes its sign from confident neighbours instead, in [0, 1).
    double unsure_threshold = 0.3;
    /// A point farther than this from the plane fitted to its k nearest neighbours is an
    /// off-surface outlier and is removed, mm, > 0 (infinity keeps every point). Lone outliers
    /// that survive the filters within a millimetre or two of a wall (the bore, or inside the wall
    /// material, where no radial gap betrays them) otherwise raise a spike of the wall's RIMLS
    /// surface (1.3 mm on a synth pipe); a pit with the steepest bottom curvature a pipe shows
    /// (radius 8 mm) stays within ~0.2 mm of its neighbourhood planes.
    double max_plane_distance = 0.5;

    /// Throws ConfigError naming the first field out of range.
    void Validate() const;
};

/// What the orientation did.
struct NormalsReport {
    std::size_t points = 0;      ///< normals written
    std::size_t flipped = 0;     ///< normals whose sign was reversed (prior or propagation)
    std::size_t unsure = 0;      ///< normals with |n · e_r| < unsure_threshold
    std::size_t propagated = 0;  ///< unsure normals oriented from a neighbour over the k-NN graph
    /// Unsure normals with no confident point in their k-NN component: oriented by the sign of
    /// n · e_r alone.
    std::size_t unresolved = 0;
    /// Points removed as off-surface outliers (EstimateWallNormals only).
    std::size_t off_surface = 0;
};

/// Fits a unit normal to every point of one wall (PCA of its k nearest neighbours), orients it
/// with OrientWallNormals and removes the points farther than `max_plane_distance` from their
/// neighbourhood's plane (the others keep their order). Overwrites `wall_points.normals`. Pipe
/// frame (axis = x), mm.
/// Deterministic whatever the thread count. Throws ConfigError on bad params or wall == kUnknown,
/// InputError when the cloud has fewer than 3 points.
NormalsReport EstimateWallNormals(PointCloud& wall_points, Wall wall,
                                  const NormalParams& params = {});

/// Orients the existing normals of one wall by the radial prior (outer wall: away from the axis,
/// inner wall: toward it). Normals with |n · e_r| < unsure_threshold are oriented instead from
/// already oriented neighbours, strongest |n_i · n_j| link first over the k-NN graph (Hoppe et al.
/// 1992 style propagation seeded by the confident normals). Normals are renormalised. Throws
/// ConfigError on bad params or wall == kUnknown, InputError when normals are missing or zero.
NormalsReport OrientWallNormals(PointCloud& wall_points, Wall wall,
                                const NormalParams& params = {});

}  // namespace pipewall
