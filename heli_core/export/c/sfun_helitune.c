/* A Simulink S-function (level 2, C MEX) around the exported controller: a template for a
 * QUARC / Simulink model of the rig. Build it in MATLAB beside the other files:
 *     mex sfun_helitune.c helitune_controller.c
 * (it needs MATLAB's simstruc.h; HeliTune's tests compile the controller and params.h, not this file).
 *
 * Inputs (each a vector, double):  1: readings (3): encoder counts (params.encoders = 1) or angles [rad]
 *                                  2: rates [rad/s] (3; unused when params.rate_filtered = 1)
 *                                  3: references eps, deps, psi, dpsi (4)
 * Outputs:                         1: motor voltages front, back [V] (2)
 *                                  2: commanded forces front, back [N] (2)
 *                                  3: the adaptive weights (21) or PID integrals (first 3), after the sample
 * Sample time: params.h's sample_time (discrete, fixed). The state lives in a PWork pointer. */
#define S_FUNCTION_NAME sfun_helitune
#define S_FUNCTION_LEVEL 2

#include "simstruc.h"

#include "helitune_controller.h"
#include "params.h"

static void mdlInitializeSizes(SimStruct *S) {
    ssSetNumSFcnParams(S, 0);
    if (!ssSetNumInputPorts(S, 3)) return;
    ssSetInputPortWidth(S, 0, 3);
    ssSetInputPortWidth(S, 1, 3);
    ssSetInputPortWidth(S, 2, 4);
    ssSetInputPortDirectFeedThrough(S, 0, 1);
    ssSetInputPortDirectFeedThrough(S, 1, 1);
    ssSetInputPortDirectFeedThrough(S, 2, 1);
    if (!ssSetNumOutputPorts(S, 3)) return;
    ssSetOutputPortWidth(S, 0, 2);
    ssSetOutputPortWidth(S, 1, 2);
    ssSetOutputPortWidth(S, 2, 3 * HELITUNE_N_RULES);
    ssSetNumSampleTimes(S, 1);
    ssSetNumPWork(S, 1);
}

static void mdlInitializeSampleTimes(SimStruct *S) {
    const helitune_params params = HELITUNE_PARAMS_INIT;
    ssSetSampleTime(S, 0, params.sample_time);
    ssSetOffsetTime(S, 0, 0.0);
}

#define MDL_START
static void mdlStart(SimStruct *S) {
    const helitune_params params = HELITUNE_PARAMS_INIT;
    helitune_state *state = (helitune_state *)calloc(1, sizeof(helitune_state));
    helitune_init(state, &params);
    ssGetPWork(S)[0] = state;
}

/* The block's inputs as the controller's readings and references. */
static void read_inputs(SimStruct *S, helitune_measurements *m, helitune_references *r) {
    InputRealPtrsType readings = ssGetInputPortRealSignalPtrs(S, 0);
    InputRealPtrsType rates = ssGetInputPortRealSignalPtrs(S, 1);
    InputRealPtrsType refs = ssGetInputPortRealSignalPtrs(S, 2);
    int i;
    for (i = 0; i < 3; i++) {
        m->counts[i] = (int32_t)(*readings[i]);
        m->angles[i] = *readings[i];
        m->rates[i] = *rates[i];
    }
    r->eps = *refs[0];
    r->deps = *refs[1];
    r->psi = *refs[2];
    r->dpsi = *refs[3];
}

/* Outputs from a copy of the state (Simulink may ask for them more than once a sample);
 * mdlUpdate then steps the state itself once. */
static void mdlOutputs(SimStruct *S, int_T tid) {
    helitune_state next = *(helitune_state *)ssGetPWork(S)[0];
    real_T *volts = ssGetOutputPortRealSignal(S, 0);
    real_T *forces = ssGetOutputPortRealSignal(S, 1);
    real_T *weights = ssGetOutputPortRealSignal(S, 2);
    helitune_measurements m;
    helitune_references r;
    helitune_outputs out;
    int i;
    (void)tid;
    read_inputs(S, &m, &r);
    helitune_step(&next, &m, &r, &out);
    volts[0] = out.volts_front;
    volts[1] = out.volts_back;
    forces[0] = out.f_front;
    forces[1] = out.f_back;
    for (i = 0; i < 3 * HELITUNE_N_RULES; i++)
        weights[i] = next.p.controller == HELITUNE_FUZZY ? next.weights[i] : (i < 3 ? next.integrals[i] : 0.0);
}

#define MDL_UPDATE
static void mdlUpdate(SimStruct *S, int_T tid) {
    helitune_measurements m;
    helitune_references r;
    helitune_outputs out;
    (void)tid;
    read_inputs(S, &m, &r);
    helitune_step((helitune_state *)ssGetPWork(S)[0], &m, &r, &out);
}

static void mdlTerminate(SimStruct *S) {
    free(ssGetPWork(S)[0]);
}

#ifdef MATLAB_MEX_FILE
#include "simulink.c"
#else
#include "cg_sfun.h"
#endif
