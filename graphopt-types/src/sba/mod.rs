//! Bundle adjustment, as g2o's `types_sba` / `types_six_dof_expmap` and the BAL benchmark:
//!
//! - [`CameraParameters`] (g2o's `PARAMS_CAMERAPARAMETERS id f cx cy baseline`): a pinhole
//!   `π(P) = (fx·Px/Pz + cx, fy·Py/Pz + cy)`, and the right camera of a rectified stereo pair at
//!   `x = baseline`;
//! - [`EdgeProjectXYZ2UV`] (`EDGE_PROJECT_XYZ2UV:EXPMAP`): a point seen by a
//!   [`VertexSE3Expmap`](crate::VertexSE3Expmap) camera, error `z − π(T X)` (g2o's sign);
//! - [`EdgeProjectXYZ2UVU`] (`EDGE_PROJECT_XYZ2UVU:EXPMAP`): the stereo variant, error
//!   `z − (u, v, u_right)`;
//! - [`VertexBalCamera`] and [`EdgeBalProjection`]: the camera model of the BAL datasets
//!   (Agarwal et al. 2010): `P = R(r) X + t`, `p = −P.xy / P.z`,
//!   `ρ(p) = 1 + k₁‖p‖² + k₂‖p‖⁴`, predicted pixel `f ρ(p) p`, error `predicted − observed`,
//!   unit information.
//!
//! Every edge has an analytic Jacobian, checked against central differences in the tests.

mod bal;
mod camera;
mod g2o;

pub use bal::{rodrigues, EdgeBalProjection, VertexBalCamera};
pub use camera::{CameraParameters, EdgeProjectXYZ2UV, EdgeProjectXYZ2UVU};
pub(crate) use g2o::register_params;
pub use g2o::{set_camera_parameters, UnequalFocalLengths, CAMERA_PARAMETERS_TAG};
