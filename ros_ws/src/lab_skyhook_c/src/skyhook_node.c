/* A lab's own controller node in C on rcl (issue 36): the paper's skyhook, u = k dz_B.
 *
 * It uses nothing of the toolkit but its messages. What a node in the controller's place must
 * do, in any language:
 *   - subscribe quarter_car/state and road/preview, publish actuator/command (airspring_msgs),
 *     with the loop's QoS: reliable, transient local, keep last 1000;
 *   - compute sample k from the inputs' samples k-1 (sample 0 from the initial zeros, once the
 *     run's /clock has started), stamp it tick * 1 ms and give its tick;
 *   - apply the output limit u_max and set saturated.
 * In lockstep the inputs pace it, so its record equals the built-in skyhook's (a test). It
 * reads k_dz_b and u_max from its params file (--ros-args --params-file, as the orchestrator
 * gives every node); the toolkit's other parameters there are ignored.
 *
 *   ros2 run lab_skyhook_c skyhook_node --ros-args --params-file controller.yaml
 */
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <rcl/error_handling.h>
#include <rcl/rcl.h>
#include <rcl_yaml_param_parser/parser.h>
#include <rcl_yaml_param_parser/types.h>
#include <rcutils/allocator.h>

#include "airspring_msgs/msg/actuator_command.h"
#include "airspring_msgs/msg/quarter_car_state.h"
#include "airspring_msgs/msg/road_preview.h"
#include "rosgraph_msgs/msg/clock.h"

#define RING 8192 /* samples held per input: far above the graph's lookahead */

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int sig) { (void)sig; stop_requested = 1; }

typedef struct {
  double k_dz_b, u_max;
  double dz_b[RING];
  int64_t state_tick[RING], road_tick[RING];
  int64_t next;
  int started;
} law_t;

/* k_dz_b and u_max from the parameters given (the node's own, or those for every node) */
static void read_params(const rcl_context_t *ctx, law_t *law) {
  rcl_params_t *params = NULL;
  if (rcl_arguments_get_param_overrides(&ctx->global_arguments, &params) != RCL_RET_OK ||
      params == NULL) {
    return;
  }
  for (size_t i = 0; i < params->num_nodes; ++i) {
    const char *node = params->node_names[i];
    if (strcmp(node, "/**") != 0 && strcmp(node, "controller") != 0 &&
        strcmp(node, "/controller") != 0) {
      continue;
    }
    const rcl_node_params_t *np = &params->params[i];
    for (size_t j = 0; j < np->num_params; ++j) {
      const rcl_variant_t *v = &np->parameter_values[j];
      double x;
      if (v->double_value) {
        x = *v->double_value;
      } else if (v->integer_value) {
        x = (double)*v->integer_value;
      } else {
        continue;
      }
      if (strcmp(np->parameter_names[j], "k_dz_b") == 0) law->k_dz_b = x;
      if (strcmp(np->parameter_names[j], "u_max") == 0) law->u_max = x;
    }
  }
  rcl_yaml_node_struct_fini(params);
}

/* every sample whose inputs (of the sample before) have arrived, in order */
static int compute(law_t *law, const rcl_publisher_t *pub, airspring_msgs__msg__ActuatorCommand *msg) {
  while (law->started) {
    int64_t k = law->next, j = (k - 1 + RING) % RING;
    if (k > 0 && (law->state_tick[j] != k - 1 || law->road_tick[j] != k - 1)) return 0;
    double dz_b = k > 0 ? law->dz_b[j] : 0.0;
    double u = law->k_dz_b * dz_b;
    msg->tick = (uint64_t)k;
    msg->u_unsat = u;
    msg->saturated = fabs(u) > law->u_max;
    msg->u_act = u > law->u_max ? law->u_max : (u < -law->u_max ? -law->u_max : u);
    msg->status = 0;
    int64_t ns = k * 1000000;
    msg->header.stamp.sec = (int32_t)(ns / 1000000000);
    msg->header.stamp.nanosec = (uint32_t)(ns % 1000000000);
    if (rcl_publish(pub, msg, NULL) != RCL_RET_OK) {
      fprintf(stderr, "skyhook_node: publish failed: %s\n", rcl_get_error_string().str);
      rcl_reset_error();
      return -1;
    }
    law->next = k + 1;
  }
  return 0;
}

static rmw_qos_profile_t loop_qos(void) {
  rmw_qos_profile_t q = rmw_qos_profile_default;
  q.history = RMW_QOS_POLICY_HISTORY_KEEP_LAST;
  q.depth = 1000;
  q.reliability = RMW_QOS_POLICY_RELIABILITY_RELIABLE;
  q.durability = RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL;
  return q;
}

#define CHECK(call)                                                                       \
  do {                                                                                    \
    if ((call) != RCL_RET_OK) {                                                           \
      fprintf(stderr, "skyhook_node: %s failed: %s\n", #call, rcl_get_error_string().str); \
      return 1;                                                                           \
    }                                                                                     \
  } while (0)

static law_t law;

int main(int argc, char **argv) {
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  law.k_dz_b = -1750.0; /* the paper's HiL skyhook gain [N s/m] */
  law.u_max = 1180.0;   /* Table 1's force range [N] */
  for (int i = 0; i < RING; ++i) law.state_tick[i] = law.road_tick[i] = -1;

  rcl_allocator_t alloc = rcl_get_default_allocator();
  rcl_init_options_t opts = rcl_get_zero_initialized_init_options();
  CHECK(rcl_init_options_init(&opts, alloc));
  rcl_context_t ctx = rcl_get_zero_initialized_context();
  CHECK(rcl_init(argc, (const char *const *)argv, &opts, &ctx));
  read_params(&ctx, &law);

  rcl_node_t node = rcl_get_zero_initialized_node();
  rcl_node_options_t nopts = rcl_node_get_default_options();
  CHECK(rcl_node_init(&node, "controller", "", &ctx, &nopts));

  rcl_publisher_t pub = rcl_get_zero_initialized_publisher();
  rcl_publisher_options_t popts = rcl_publisher_get_default_options();
  popts.qos = loop_qos();
  CHECK(rcl_publisher_init(&pub, &node, ROSIDL_GET_MSG_TYPE_SUPPORT(airspring_msgs, msg, ActuatorCommand),
                           "actuator/command", &popts));
  rcl_subscription_options_t sopts = rcl_subscription_get_default_options();
  sopts.qos = loop_qos();
  rcl_subscription_t s_state = rcl_get_zero_initialized_subscription();
  rcl_subscription_t s_road = rcl_get_zero_initialized_subscription();
  rcl_subscription_t s_clock = rcl_get_zero_initialized_subscription();
  CHECK(rcl_subscription_init(&s_state, &node,
                              ROSIDL_GET_MSG_TYPE_SUPPORT(airspring_msgs, msg, QuarterCarState),
                              "quarter_car/state", &sopts));
  CHECK(rcl_subscription_init(&s_road, &node,
                              ROSIDL_GET_MSG_TYPE_SUPPORT(airspring_msgs, msg, RoadPreview),
                              "road/preview", &sopts));
  CHECK(rcl_subscription_init(&s_clock, &node, ROSIDL_GET_MSG_TYPE_SUPPORT(rosgraph_msgs, msg, Clock),
                              "/clock", &sopts));

  rcl_wait_set_t ws = rcl_get_zero_initialized_wait_set();
  CHECK(rcl_wait_set_init(&ws, 3, 0, 0, 0, 0, 0, &ctx, alloc));
  airspring_msgs__msg__QuarterCarState state;
  airspring_msgs__msg__RoadPreview road;
  airspring_msgs__msg__ActuatorCommand cmd;
  rosgraph_msgs__msg__Clock clock;
  airspring_msgs__msg__QuarterCarState__init(&state);
  airspring_msgs__msg__RoadPreview__init(&road);
  airspring_msgs__msg__ActuatorCommand__init(&cmd);
  rosgraph_msgs__msg__Clock__init(&clock);

  int rc = 0;
  while (!stop_requested && rc == 0) {
    CHECK(rcl_wait_set_clear(&ws));
    CHECK(rcl_wait_set_add_subscription(&ws, &s_state, NULL));
    CHECK(rcl_wait_set_add_subscription(&ws, &s_road, NULL));
    CHECK(rcl_wait_set_add_subscription(&ws, &s_clock, NULL));
    rcl_ret_t w = rcl_wait(&ws, RCL_MS_TO_NS(100));
    if (w == RCL_RET_TIMEOUT) continue;
    if (w != RCL_RET_OK) break;
    while (rcl_take(&s_clock, &clock, NULL, NULL) == RCL_RET_OK) law.started = 1;
    while (rcl_take(&s_state, &state, NULL, NULL) == RCL_RET_OK) {
      int64_t t = (int64_t)state.tick;
      law.dz_b[t % RING] = state.dz_b;
      law.state_tick[t % RING] = t;
    }
    while (rcl_take(&s_road, &road, NULL, NULL) == RCL_RET_OK) {
      int64_t t = (int64_t)road.tick;
      law.road_tick[t % RING] = t;
    }
    rc = compute(&law, &pub, &cmd);
  }

  airspring_msgs__msg__QuarterCarState__fini(&state);
  airspring_msgs__msg__RoadPreview__fini(&road);
  airspring_msgs__msg__ActuatorCommand__fini(&cmd);
  rosgraph_msgs__msg__Clock__fini(&clock);
  if (rcl_wait_set_fini(&ws) != RCL_RET_OK) rcl_reset_error();
  if (rcl_subscription_fini(&s_clock, &node) != RCL_RET_OK) rcl_reset_error();
  if (rcl_subscription_fini(&s_road, &node) != RCL_RET_OK) rcl_reset_error();
  if (rcl_subscription_fini(&s_state, &node) != RCL_RET_OK) rcl_reset_error();
  if (rcl_publisher_fini(&pub, &node) != RCL_RET_OK) rcl_reset_error();
  if (rcl_node_fini(&node) != RCL_RET_OK) rcl_reset_error();
  if (rcl_shutdown(&ctx) != RCL_RET_OK) rcl_reset_error();
  if (rcl_context_fini(&ctx) != RCL_RET_OK) rcl_reset_error();
  return rc;
}
