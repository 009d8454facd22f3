#pragma once

/// How class probabilities travel in a reply (CreateSessionRequest.probs_encoding,
/// EnvSpec.class_probs_encoding; docs/protocol.md#compact-observations). Each cell's row of k
/// probabilities is encoded on its own:
///   float32  as computed (4 bytes a value);
///   float16  IEEE half precision, round to nearest even (2 bytes; error ≤ 2^-12 on [0, 1]);
///   uint8    fixed point q / 255 (1 byte), the row's q summing to exactly 255 (largest
///            remainder), so a decoded row sums to 1 and each value is within 1/255 of its own.
/// Both clients (RemoteEnv, the Python client) decode to float32.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace cleanarena::server {

enum class ProbsEncoding { kFloat32, kFloat16, kUint8 };

/// "float32", "float16", "uint8": the tensor dtype and the spec's name.
const char* ProbsEncodingName(ProbsEncoding e);
/// Bytes per value.
size_t ProbsEncodingBytes(ProbsEncoding e);
/// Parses a ProbsEncodingName; false for anything else.
bool ParseProbsEncoding(const std::string& name, ProbsEncoding* out);

/// Encodes `rows` rows of k probabilities (each in [0, 1]) into out (rows·k·bytes).
void EncodeProbs(ProbsEncoding e, const float* probs, size_t rows, size_t k, char* out);
/// Decodes what EncodeProbs wrote (rows·k values) into float32.
void DecodeProbs(ProbsEncoding e, const char* in, size_t rows, size_t k, float* out);

/// One env's rows encoded step after step, each row re-encoded only when it changed since the
/// last call (a table mostly stays as it was: GridEnv re-reads one cell a step), so that the
/// compact encodings cost little more than float32's copy. Not thread-safe: one per env.
class ProbsEncoder {
 public:
  explicit ProbsEncoder(ProbsEncoding e = ProbsEncoding::kFloat32) : e_(e) {}
  ProbsEncoding encoding() const { return e_; }
  /// As EncodeProbs(encoding(), probs, rows, k, out).
  void Encode(const float* probs, size_t rows, size_t k, char* out);

 private:
  ProbsEncoding e_;
  std::vector<float> seen_;  // the rows last encoded
  std::vector<char> sent_;   // their encoding
};

/// IEEE 754 binary16 from and to float, round to nearest even (subnormals, infinities, NaN kept).
uint16_t FloatToHalf(float f);
float HalfToFloat(uint16_t h);

}  // namespace cleanarena::server
