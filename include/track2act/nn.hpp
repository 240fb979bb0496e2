// track2act nn: layers, attention, GEMM kernels (fp32 and bf16), ResNet18-GN, the DiT and its blocks, point features,
// weights by name.
#pragma once

#include <track2act/nn/adaln_blocks.hpp>
#include <track2act/nn/attention.hpp>
#include <track2act/nn/dit.hpp>
#include <track2act/nn/gemm.hpp>
#include <track2act/nn/gemm_bf16.hpp>
#include <track2act/nn/layers.hpp>
#include <track2act/nn/point_features.hpp>
#include <track2act/nn/resnet.hpp>
#include <track2act/nn/track_network.hpp>
#include <track2act/nn/weights.hpp>
