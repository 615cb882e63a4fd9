"""What is done with a dataset without training on it (`recipe data info / check / stats / subsample /
combine`): above recipe.tasks, whose environments they read, and recipe.data, which tasks read."""
