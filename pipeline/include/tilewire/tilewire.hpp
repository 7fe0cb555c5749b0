// tilewire's frame API in one include, and its names in one namespace: what
// a renderer needs to composite a frame each call (tw::Pipeline with its
// config, the source image and the framebuffer, the display sinks), the
// job and device it runs on (tw::Bootstrap, tw::Device), and the pixel
// formats and operators it chooses between. The layers' own headers
// (tilewire/<layer>/...) stay for what goes below the frame API: channels,
// barriers, routes, the kernels one by one.
//
//   #include "tilewire/tilewire.hpp"
//   tw::Bootstrap boot(tw::BootstrapConfig::from_environment());
//   auto device = tw::Device::open("", {boot.rank(), boot.job_key()});
//   tw::PipelineConfig config;
//   tw::Pipeline pipeline(*device, boot, config);
#pragma once

#include "tilewire/compositor/pixel.hpp"
#include "tilewire/compositor/user_operator.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/pipeline/display_sink.hpp"
#include "tilewire/pipeline/frame_stats.hpp"
#include "tilewire/pipeline/image.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw {

// The job and the transport.
using verbs::Bootstrap;
using verbs::BootstrapConfig;
using verbs::Device;
using verbs::DeviceOptions;

// The frame.
using pipeline::Declaration;
using pipeline::DepthWire;
using pipeline::DisplaySink;
using pipeline::Framebuffer;
using pipeline::FrameStats;
using pipeline::Pipeline;
using pipeline::PipelineConfig;
using pipeline::PngSink;
using pipeline::Rect;
using pipeline::SourceImage;

// Pixels and how they combine.
using compositor::Operator;
using compositor::PixelFormat;

}  // namespace tw
