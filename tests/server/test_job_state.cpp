// The job state machine the engine enforces.
#include <gtest/gtest.h>

#include "navcal/server/jobs/job_state.hpp"

using namespace navcal::server::jobs;

namespace {
const JobState kAll[] = {JobState::Queued,   JobState::Running,  JobState::AwaitingOperator, JobState::Analysing,
                         JobState::InReview, JobState::Approved, JobState::Issued,           JobState::Done,
                         JobState::Failed,   JobState::Cancelled, JobState::Interrupted};
}

TEST(JobState, NamesRoundTrip) {
  for (auto s : kAll) EXPECT_EQ(job_state_from(to_string(s)), s) << to_string(s);
  EXPECT_EQ(to_string(JobState::AwaitingOperator), "awaiting_operator");
  EXPECT_EQ(to_string(JobState::InReview), "in_review");
  EXPECT_FALSE(job_state_from("Running"));
  EXPECT_FALSE(job_state_from("paused"));
}

TEST(JobState, TheLifecycleOfTheDesign) {
  // queued → running ⇄ awaiting_operator → analysing → in_review → approved → issued
  EXPECT_TRUE(can_transition(JobState::Queued, JobState::Running));
  EXPECT_TRUE(can_transition(JobState::Running, JobState::AwaitingOperator));
  EXPECT_TRUE(can_transition(JobState::AwaitingOperator, JobState::Running));
  EXPECT_TRUE(can_transition(JobState::Running, JobState::Analysing));
  EXPECT_TRUE(can_transition(JobState::Analysing, JobState::InReview));
  EXPECT_TRUE(can_transition(JobState::InReview, JobState::Approved));
  EXPECT_TRUE(can_transition(JobState::Approved, JobState::Issued));
  // A rejection goes back to the performer; an interrupted job is resumed or closed.
  EXPECT_TRUE(can_transition(JobState::InReview, JobState::Done));
  EXPECT_TRUE(can_transition(JobState::Interrupted, JobState::Queued));
  EXPECT_TRUE(can_transition(JobState::Interrupted, JobState::Cancelled));
}

TEST(JobState, WhatMayNeverHappen) {
  EXPECT_FALSE(can_transition(JobState::Cancelled, JobState::Running)) << "a cancelled job never starts";
  EXPECT_FALSE(can_transition(JobState::Queued, JobState::Done)) << "nothing is done without running";
  EXPECT_FALSE(can_transition(JobState::Running, JobState::Issued)) << "no certificate without review";
  EXPECT_FALSE(can_transition(JobState::Done, JobState::Approved)) << "approval needs a review";
  EXPECT_FALSE(can_transition(JobState::Queued, JobState::Interrupted)) << "only a running job is interrupted";
  for (auto s : kAll) {
    EXPECT_FALSE(can_transition(JobState::Issued, s)) << "an issued certificate is final";
    EXPECT_FALSE(can_transition(JobState::Failed, s));
    EXPECT_FALSE(can_transition(s, s)) << to_string(s) << " to itself";
  }
}

TEST(JobState, ActiveAndFinished) {
  int active = 0;
  for (auto s : kAll) {
    EXPECT_FALSE(is_active(s) && is_finished(s)) << to_string(s);
    active += is_active(s);
  }
  EXPECT_EQ(active, 3);
  EXPECT_TRUE(is_finished(JobState::Interrupted));
  EXPECT_FALSE(is_finished(JobState::Queued));
}
