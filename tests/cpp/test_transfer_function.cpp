#include <gtest/gtest.h>
#include <cmath>
#include <sinew/error.h>
#include <sinew/transfer_function.h>

using namespace sinew;
using TF = TransferFunction;

TEST(TransferFunction, LinearInterpolatesAndClampsAtTheEnds) {
  TF tf(-1000, 1000, {{0.75f, {0, 0, 1, 1}}, {0.25f, {1, 0, 0, 0}}});  // unsorted on purpose
  EXPECT_FLOAT_EQ(tf.evaluate_normalised(0.0f)[0], 1.0f);
  EXPECT_FLOAT_EQ(tf.evaluate_normalised(0.5f)[0], 0.5f);
  EXPECT_FLOAT_EQ(tf.evaluate_normalised(0.5f)[2], 0.5f);
  EXPECT_FLOAT_EQ(tf.evaluate_normalised(1.0f)[2], 1.0f);
  EXPECT_FLOAT_EQ(tf.normalise(0.0f), 0.5f);
  EXPECT_FLOAT_EQ(tf.normalise(5000.0f), 1.0f);
  EXPECT_FLOAT_EQ(tf.evaluate(-500.0f)[3], 0.0f);   // t = 0.25
  EXPECT_FLOAT_EQ(tf.evaluate(250.0f)[3], 0.75f);   // t = 0.625
}

TEST(TransferFunction, ConstantHoldsTheLeftStop) {
  TF tf(0, 1, {{0.0f, {1, 0, 0, 1}}, {0.5f, {0, 1, 0, 1}}}, TF::Interpolation::Constant);
  EXPECT_FLOAT_EQ(tf.evaluate_normalised(0.49f)[0], 1.0f);
  EXPECT_FLOAT_EQ(tf.evaluate_normalised(0.5f)[1], 1.0f);
  EXPECT_FLOAT_EQ(tf.evaluate_normalised(0.9f)[1], 1.0f);
}

TEST(TransferFunction, StepCorrectionOfOpacity) {
  TF tf(0, 1, {{0.0f, {1, 1, 1, 0.5f}}});
  EXPECT_FLOAT_EQ(tf.evaluate_step(0.3f, 1.0f)[3], 0.5f);
  EXPECT_FLOAT_EQ(tf.evaluate_step(0.3f, 0.5f)[3], 1.0f - std::sqrt(0.5f));
  EXPECT_FLOAT_EQ(tf.evaluate_step(0.3f, 2.0f)[3], 0.75f);
}

TEST(TransferFunction, RejectsEmptyStopsAndBadWindows) {
  EXPECT_THROW(TF(0, 1, {}), Error);
  EXPECT_THROW(TF(1, 1, {{0.0f, {1, 1, 1, 1}}}), Error);
}
