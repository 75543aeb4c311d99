function mfeval_rate(mfeval_dir, tir_file, inputs_csv, use_mode)
% MFEVAL_RATE  Time MFeval 4.3.1 on a table of inputs in one batch call (GNU Octave).
%
%   mfeval_rate(MFEVAL_DIR, TIR_FILE, INPUTS_CSV, USE_MODE) reads the property file once, then times one
%   Solver.fullSteadyState call on all rows of INPUTS_CSV (header line, then Fz,kappa,alpha,gamma,phit,Vx,P),
%   best of two, and prints "mfeval_rows_per_s=<rate>" (start-up and file reading excluded).
%   MFEVAL_DIR holds MFeval's "+mfeval" package, obtained separately (see mfeval_setup.m).

  shim = mfeval_setup(mfeval_dir);
  params = mfeval.readTIR(tir_file);
  solver = mfeval.Solver;
  inputs = dlmread(inputs_csv, ',', 1, 0);
  best = Inf;
  for k = 1:2
    t0 = tic();
    solver.fullSteadyState(params, inputs, use_mode);
    best = min(best, toc(t0));
  end
  printf('mfeval_rows_per_s=%.17g\n', rows(inputs) / best);
  rmpath(shim);
  confirm_recursive_rmdir(false);
  rmdir(shim, 's');
end
