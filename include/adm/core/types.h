// Small fixed-size vectors used throughout adm. (u,v) parameters are always double: after L
// bisection levels edges shrink by 2^(-L/2), which float cannot follow for long.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace adm {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec3f = Eigen::Vector3f;

}  // namespace adm
